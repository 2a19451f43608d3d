"""``python -m gait_core._batch_worker``: a worker process of :func:`gait_core.batch.measure_many`."""
import sys

from gait_core.batch import worker_main

if __name__ == "__main__":
    sys.exit(worker_main(sys.argv[1:]))
