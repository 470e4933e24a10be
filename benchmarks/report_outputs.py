"""The --json/--md/--figure outputs shared by the analysis benchmarks (averaging_windows, fit_identifiability,
high_i_bins, segregation_law, segregation_predict): checked before any work with the package's one output-path check, written atomically."""

from __future__ import annotations

import json

from bedload.errors import InputError
from bedload.io.atomic import write_text
from bedload.io.paths import check_output_file


def check_report_outputs(parser, args) -> None:
    """parser.error (exit 2, one line) when ``args.json``, ``args.md`` or (where the benchmark has one)
    ``args.figure`` cannot be written."""
    for path, flag in ((args.json, "--json"), (args.md, "--md"), (getattr(args, "figure", None), "--figure")):
        if path is not None:
            try:
                check_output_file(path, flag, literal=True)
            except InputError as error:
                parser.error(str(error))


def write_report(report: str, result, args) -> None:
    """Print the markdown ``report``; write it to ``args.md`` and ``result`` as JSON to ``args.json``."""
    print(report)
    if args.md:
        write_text(args.md, report)
    if args.json:
        write_text(args.json, json.dumps(result, indent=2) + "\n")
