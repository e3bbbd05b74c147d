"""``python -m brdfz.models.mainnet_graphs [OUT_DIR]``: regenerate the shipped mainNet graphs."""

import sys

from . import HERE, generate

for p in generate(sys.argv[1] if len(sys.argv) > 1 else HERE):
    print(p)
