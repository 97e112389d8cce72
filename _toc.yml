format: jb-book
root: book/index
parts:
  - caption: The paper and the model
    chapters:
      - file: book/01_introduction
  - caption: Reference
    chapters:
      - file: book/api
      - file: book/bibliography
