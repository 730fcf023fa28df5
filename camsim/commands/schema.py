"""``camsim schema``: the JSON Schema of the config (draft 2020-12), the same as the shipped
``camsim/config.schema.json`` that every shipped scene names for editors."""
from __future__ import annotations

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    pass


def main(args) -> int:
    from .. import config

    print(json.dumps(config.json_schema(), indent=2))
    return 0
