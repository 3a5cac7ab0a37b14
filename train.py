#!/usr/bin/env python
"""Train PPO or SAC on a balance_env id: a thin wrapper of ``balance-train``
(:func:`balance_env.agents.train.main`; ``python train.py --help``)."""

import os
import sys

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # before numpy: the balancer's tiny BLAS calls are slower threaded

from balance_env.agents.train import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
