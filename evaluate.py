#!/usr/bin/env python
"""Benchmark the controllers on seeded push suites: a thin wrapper of
:func:`balance_env.benchmark.cli.main` (also installed as ``balance-evaluate``).

    python evaluate.py --help
"""

import sys

from balance_env.benchmark.cli import main

if __name__ == "__main__":
    sys.exit(main())
