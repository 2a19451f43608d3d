"""Scripts with bpy 4.5 as a Python module: registering the add-on must not keep Python from exiting.

The bpy 4.5 module hangs at interpreter exit while an operator class is still registered (5.0
does not), so ``addon.cli make`` or any pipeline script never returned on 4.5; the add-on now
unregisters itself at exit when bpy runs as a module (``addon._compat.unregister_at_exit``).
"""
from __future__ import annotations

import subprocess
import sys

from _lts import ROOT

SCRIPT = "import sys; sys.path.insert(0, sys.argv[1]); import bpy, addon; addon.register(); print('registered')"


def test_a_script_that_registers_the_addon_exits_on_45():
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(ROOT)], capture_output=True, text=True, timeout=60,
                          cwd=ROOT)
    assert done.returncode == 0 and "registered" in done.stdout, done.stderr[-2000:]
