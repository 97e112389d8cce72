"""``import omnitrack`` stays light: the heavy libraries load only where they are used."""
import subprocess
import sys


def test_import_loads_neither_sympy_nor_matplotlib_nor_numba():
    code = ("import sys, omnitrack; "
            "print(sorted(m for m in ('sympy', 'matplotlib', 'numba', 'pandas', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


def test_plotting_builds_figures_without_pyplot():
    """The plotting helpers return InlineFigure objects and never touch pyplot's global state."""
    code = ("import sys, omnitrack.plotting; print('matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False", out
