"""Flight data from a flight model nobody on this project wrote: JSBSim's AH-1S helicopter,
flown by hexbench's pilot model through the thesis' tasks (sec. 3.1, Tables 3.1-3.4).

``session`` runs JSBSim (the aircraft, the atmosphere, the AFCS variant, FGNetFDM over UDP);
``pilot`` is the outer-loop pilot model that commands the AFCS attitude trims and the
collective; ``tasks`` defines hover, sidestep and superslide; ``performance`` scores the flown
task against the desired/adequate boundaries; ``fly`` runs a task and ``record`` writes the
CSV with its provenance. The numbers chosen here live in ``bench/data/flight/flight.toml``.

Imports only ``bench.records`` and ``cwa``. Exports nothing at import time (JSBSim is
imported by the modules that need it).
"""
