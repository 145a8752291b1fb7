"""pytest setup for tools/caustic_bench: the package is imported from tools/ (as tools/bench does)."""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))  # tools/: caustic_bench
sys.path.insert(0, HERE)                                    # synthetic.py
