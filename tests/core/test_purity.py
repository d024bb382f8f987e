"""The numeric core is pure: importing it loads no I/O library."""

import subprocess
import sys


def test_core_imports_no_io_library() -> None:
    code = (
        "import sys, importlib, pkgutil, tfdaemon.core as c\n"
        "for m in pkgutil.iter_modules(c.__path__):\n"
        "    importlib.import_module('tfdaemon.core.' + m.name)\n"
        "bad = [n for n in ('can', 'cantools', 'yaml', 'prometheus_client') if n in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"tfdaemon.core pulled in I/O libraries: {out.stdout}"
