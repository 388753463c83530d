"""Aircraft signals in and results out: flight-data records, their readers and writers.

``flightdata`` (the record type ``FlightData``, ``validate``, ``resample``), ``readers``
(``read_flight_data``: any supported file by suffix), ``csvfile`` (the default CSV format:
``read_csv``, ``write_csv``, ``csv_text``), ``matfile`` (MATLAB .mat v5/v7.3, HDF5),
``columns`` (column maps, e.g. the HeliWorX names of thesis Table 4.2), ``inputfile`` (an
untrusted input path checked before any parser: regular file, size), ``matparse`` (what the
bounded child process that parses .mat/HDF5 runs), ``spectrum`` (PSD and statistics),
``scenario`` (the synthetic maritime superslide generator), ``output`` (a command's result set,
written whole or not at all: JSON/text/figure writers, signal deferral), ``rrd`` (a headless
.rrd file in that set), ``rerun_log`` (what goes into a recording), ``provenance`` (what
produced a result: version, commit, time, command line, input hashes, motion sets, platform)
and ``htmlpage`` (the style, tables and inline figures of the HTML reports). Imports only
``cwa`` (and ``bench.DATA_DIR``).
"""
