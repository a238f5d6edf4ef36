import dataclasses, sys
from premonitor.table import load_table
from premonitor.table.store import save_table
t = load_table(sys.argv[1])
save_table(dataclasses.replace(t, spec=dataclasses.replace(t.spec, manoeuvre_probability_by_step=())), sys.argv[2])
print(sys.argv[2], t.spec.manoeuvre_probability_by_step != ())
