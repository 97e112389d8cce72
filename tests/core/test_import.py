"""``import omnitrack`` stays light: the heavy libraries load only where they are used."""
import subprocess
import sys


def test_import_loads_numpy_only():
    """A fresh ``import omnitrack`` loads no third-party package but numpy (scipy and numba come
    with the first simulation; sympy, pandas, matplotlib only with the book layer)."""
    code = ("import sys; before = set(sys.modules); import omnitrack; "
            "print(sorted({m.split('.')[0] for m in set(sys.modules) - before} - set(sys.stdlib_module_names)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['numpy', 'omnitrack']", out


def test_core_modules_import_no_book_layer_and_no_book_dependency():
    """Walk every module of the core (omnitrack/*.py) and the core tests: none imports sympy,
    pandas, matplotlib, ipywidgets or anything from omnitrack.book, at any level -- except that
    the results' ``to_frame`` methods import pandas when called (an optional dependency, for
    pandas users; nothing else in the core needs it)."""
    import ast
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2]
    forbidden = {"sympy", "pandas", "matplotlib", "ipywidgets"}
    files = (sorted((root / "omnitrack").glob("*.py")) + sorted((root / "omnitrack" / "cli").glob("*.py"))
             + sorted((root / "tests" / "core").glob("*.py")))
    assert len(files) > 25
    offending = []
    allowed = set()  # the nodes of the to_frame methods' lazy "import pandas"
    for path in files:
        tree = ast.parse(path.read_text())
        for fn in ast.walk(tree):
            if isinstance(fn, ast.FunctionDef) and fn.name == "pandas_for" and path.name == "_results.py":
                allowed |= {id(n) for n in ast.walk(fn) if isinstance(n, ast.Import)}
        for node in ast.walk(tree):
            if id(node) in allowed:
                continue
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""] if not node.module or not node.level else [node.module]
                if node.level:  # relative: resolved against the file's package
                    package = path.relative_to(root).parent.parts
                    base = ".".join(package[:len(package) - node.level + 1])
                    names = ([f"{base}.{node.module}"] if node.module
                             else [f"{base}.{alias.name}" for alias in node.names])
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top in forbidden or name == "omnitrack.book" or name.startswith("omnitrack.book."):
                    offending.append(f"{path.relative_to(root)}: {name}")
    assert offending == []


def test_the_cli_is_core_and_runs_without_the_book_layer():
    """``python -m omnitrack simulate`` works with the book layer unimportable."""
    code = ("import sys; sys.modules['omnitrack.book'] = None; from omnitrack.cli import main; "
            "raise SystemExit(main(['simulate', '--controller', 'bounded', '--gamma', '32,32,1.5', "
            "'--q-initial', '101,-98,-2.21', '--dq-initial', '25,-15,20', '--t-final', '1']))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "ISI" in done.stdout
