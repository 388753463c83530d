"""Studies over records and motion sets: what the thesis' phases III and IV do offline.

``run`` (one flight-data record through the shell, the CWA and the bench: VMPE, envelope,
agreement of measured and predicted cues), ``agreement`` (RMS difference, correlation and delay
per axis), ``cwa_only`` (the CWA alone: the envelope it demands), ``envelope`` (the predicted
envelope over a database, Fig. 4.20), ``problem`` (the tuning problem in the bench's terms),
``tune`` (the tuning run and its outputs), ``robustness`` (the spread over a database),
``campaign`` (the Table 3.5 test matrix) and ``platform_check`` (``hexbench platform
check``). Imports every subpackage below the CLI.
"""
