"""The built-in shell kernel is cached on disk: a second process loads it instead of compiling (issue 21)."""

import json
import subprocess
import sys

import numpy as np

import ddg_shell as ds
from ddg_shell.shell import densities

_CHILD = """
import json, time
import numpy as np
import ddg_shell as ds
from ddg_shell.shell import densities
mesh = ds.mesh.cylindrical_patch(1.0, np.pi / 2, np.pi / 2, 0.4)
t0 = time.process_time()
shell = ds.ShellEnergy(mesh, ds.Material(E=1.0, nu=0.3, thickness=0.01))
for order in (0, 1, 2):
    shell.evaluate(mesh.X, order)
stats = densities._neo_hookean_kernel.stats
print(json.dumps({"hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values()),
                  "cpu": time.process_time() - t0}))
"""


def test_second_process_loads_the_kernel_from_the_cache():
    # compile (or load) here first, so that the cache is filled
    mesh = ds.mesh.cylindrical_patch(1.0, np.pi / 2, np.pi / 2, 0.4)
    ds.ShellEnergy(mesh, ds.Material(E=1.0, nu=0.3, thickness=0.01)).evaluate(mesh.X, 2)
    assert densities._neo_hookean_kernel.signatures
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, check=True)
    assert "Cannot cache" not in out.stderr, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["misses"] == 0 and result["hits"] >= 1, result
    # loading takes well under a second of CPU; compiling takes tens of seconds
    assert result["cpu"] < 5.0, result
