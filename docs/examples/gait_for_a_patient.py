"""Build the exoskeleton for a patient, solve one walking gait for it, and check the gait.

.venv/bin/python docs/examples/gait_for_a_patient.py out/example_library.json
"""

import sys
from pathlib import Path

from exotools.gait.check import check_library
from exotools.model.params import nominal_spec
from exotools.model.selection import exoskeleton
from gait_opt.library_build import build_library, new_library
from gait_opt.options import load_options

output = Path(sys.argv[1] if len(sys.argv) > 1 else "out/example_library.json")
output.parent.mkdir(parents=True, exist_ok=True)

# the lumped human + exoskeleton model of a 70 kg, 1.70 m patient
model = exoskeleton(nominal_spec().with_options(patient_mass_kg=70.0, patient_height_m=1.70))
# the four-domain direct collocation's default options: constraints, knots, solver
library = new_library(model, load_options(None, base=model.gait_options))

# one periodic gait at 0.15 m/s, solved by IPOPT on Drake's MathematicalProgram
(result,) = build_library(library, [0.15], output)
print(result["line"])

# the independent physical check: dynamics, wrench cone, ZMP, impact, periodicity
for check in check_library(library):
    print(check.line())
