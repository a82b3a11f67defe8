"""``python tests/fmu_runtime_imports.py FMU``: the distributions a pythonfmu FMU imports at run
time, one per line (JSON list), beyond the standard library and the FMU's own resources.

Loads the FMU as pythonfmu's wrapper does (``resources`` on ``sys.path``, the module named in
``slavemodule.txt`` imported, its slave class instantiated), initialises it and runs three
1 ms steps, in a fresh interpreter, then maps the loaded top-level modules to their
distributions.  Modules of FMUs nested in the resources (the system FMU's plant and
supervisor, tagged ``<package>_<hash>``) count as the FMU's own.
"""
import importlib
import importlib.metadata
import json
import os
import re
import sys
import tempfile
import zipfile

fmu = sys.argv[1]
unzip = tempfile.mkdtemp(prefix="fmu_imports_")
zipfile.ZipFile(fmu).extractall(unzip)
resources = os.path.join(unzip, "resources")
sys.path.insert(0, resources)
with open(os.path.join(resources, "slavemodule.txt"), encoding="utf-8") as f:
    module = importlib.import_module(f.read().strip())
from pythonfmu import Fmi2Slave  # noqa: E402  (the FMU's bundled copy, from its resources)

(cls,) = [c for c in vars(module).values()
          if isinstance(c, type) and issubclass(c, Fmi2Slave) and c.__module__ == module.__name__]
slave = cls(instance_name="probe", resources=resources, visible=False)
slave.setup_experiment(0.0, None, None)
slave.enter_initialization_mode()
slave.exit_initialization_mode()
for k in range(3):
    slave.do_step(k * 1e-3, 1e-3)
own = set(os.listdir(resources))
dists = importlib.metadata.packages_distributions()
found = set()
for name in {m.partition(".")[0] for m in sys.modules}:
    if (name in sys.stdlib_module_names or name in own or f"{name}.py" in own or name.startswith("_")
            or re.search(r"_[0-9a-f]{10}$", name) or name == "cython_runtime"):
        continue
    found.update(dists.get(name, [f"?{name}"]))
print(json.dumps(sorted(found)))
