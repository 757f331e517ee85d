"""The kernels' compile split across processes (bow_cloth_bringup/kernels.py): its parts reach every numba kernel
of the packages, it compiles only when the cache is cold, and a part that fails says so."""
import json
import re
import subprocess
import sys

import pytest

from bow_cloth_bringup import kernels

MODULES = ("bow_cloth_control.compiled", "bow_sim_bridge.floor", "bow_sim_bridge.sheet_solver",
           "bow_robot_bridge.registration")


def test_the_parts_reach_every_kernel():
    """Every kernel of the packages' kernel modules gets a signature from the parts, or is called by one that
    does (a callee is compiled, and cached, inside its caller)."""
    probe = f"""
import importlib, inspect, json
from numba.core.dispatcher import Dispatcher
from bow_cloth_bringup import kernels
for part in kernels.PARTS:
    exec(part)
out = {{}}
for name in {MODULES!r}:
    m = importlib.import_module(name)
    out[name] = {{k: [len(v.signatures), inspect.getsource(v.py_func)] for k, v in vars(m).items()
                 if isinstance(v, Dispatcher)}}
print(json.dumps(out))
"""
    found = json.loads(subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                                      check=True).stdout.splitlines()[-1])
    assert set(found) == set(MODULES)
    for module, dispatchers in found.items():
        assert dispatchers, module
        compiled_sources = [src for n, src in dispatchers.values() if n > 0]
        unreached = [k for k, (n, _) in dispatchers.items()
                     if n == 0 and not any(re.search(rf"\b{k}\(", src) for src in compiled_sources)]
        assert unreached == [], (module, unreached)


def test_a_warm_cache_compiles_nothing():
    assert kernels.cached()  # the session's start compiled them
    assert kernels.compile_all() is None


def test_a_cold_cache_runs_every_part_and_a_failing_or_hanging_part_says_so(monkeypatch):
    monkeypatch.setattr(kernels, "cached", lambda: False)
    monkeypatch.setattr(kernels, "PARTS", ("import sys", "import sys"))
    assert kernels.compile_all() >= 0.0
    monkeypatch.setattr(kernels, "PARTS", ("import sys", "import sys; print('no room', file=sys.stderr); "
                                                          "raise SystemExit(3)"))
    with pytest.raises(RuntimeError, match="exited 3.*no room"):
        kernels.compile_all()
    monkeypatch.setattr(kernels, "PARTS", ("import sys", "import time; time.sleep(60)"))
    with pytest.raises(RuntimeError, match="did not finish within 0.5 s"):
        kernels.compile_all(timeout=0.5)
