"""A stand-in for LIGGGHTS used ONLY to test the runner's failure paths (never for results).

FAKE_LIGGGHTS_MODE: ok | error | exit3 | hang | nomarker | segfault | mpiflaky | mpidead
"""

import os
import signal
import sys
import time

mode = os.environ.get("FAKE_LIGGGHTS_MODE", "ok")
log_name = sys.argv[sys.argv.index("-log") + 1] if "-log" in sys.argv else "log.liggghts"
with open(log_name, "w") as log:
    log.write("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, fake)\n")
    if mode == "error":
        log.write("ERROR: Unknown command: foo_bar 1 2 3 (./src/input.cpp:259)\n")
        sys.exit(1)
    if mode == "mpidead" or (mode == "mpiflaky" and not os.path.exists("mpi-tried")):
        # Open MPI's singleton start-up race (two runs starting at once); mpiflaky fails once
        open("mpi-tried", "w").close()
        sys.stderr.write("  ompi_mpi_init: ompi_rte_init failed\n*** An error occurred in MPI_Init\n")
        sys.exit(1)
    if mode == "exit3":
        sys.exit(3)
    if mode == "hang":
        log.flush()
        time.sleep(600)
    if mode == "segfault":
        log.flush()
        os.kill(os.getpid(), signal.SIGSEGV)
    if mode != "nomarker":
        log.write('print "COTCAL_RUN_COMPLETE"\nCOTCAL_RUN_COMPLETE\n')
