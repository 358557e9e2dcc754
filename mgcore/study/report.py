"""What a sweep shows — the entry point kept for `python -m mgcore.study.report` and the names other code imports.

The work is split by job:
- mgcore.study.stats: row selection, rank correlations with significance, bootstrap over walk seeds and source
  clips, Pareto fronts and their comparison at equal coverage, the density split;
- mgcore.study.verdicts: the report's claims and the rules that judge them (a trend needs p < 0.05; the report's
  own statistics; degenerate slices are "not measurable"), and the fair comparisons;
- mgcore.study.replay_quality: foot skate of every walk of every graph, exact, without synthesizing poses;
- mgcore.study.charts: the PNG charts (the report's figures, the density analysis, the fronts);
- mgcore.study.writeup: summary.md, table.md, fronts.csv, info.json and docs/experiment.md.

`python -m mgcore.study.report --data ../shared/data/bvh --docs docs` runs the default sweep on every data set and
writes docs/experiment.md with its charts in docs/figures/.
"""

from __future__ import annotations

import sys

from mgcore.study.charts import FIGURES, write_charts
from mgcore.study.stats import (
    CurveSplit,
    bootstrap,
    compare_fronts,
    density_analysis,
    front_at,
    pareto_front,
    spearman,
    spearman_test,
    split_curve,
)
from mgcore.study.verdicts import (
    FAILS,
    HOLDS,
    PARTLY,
    REPORT,
    REPORT_FIGURE8,
    UNMEASURABLE,
    Claim,
    evaluate_claims,
    fair_comparisons,
    percent_verdict,
    trend_verdict,
)
from mgcore.study.writeup import (
    Analysis,
    analyse,
    density_markdown,
    experiment_markdown,
    figure8_markdown,
    main,
    report_density_note,
    report_implied_edges,
    summary_markdown,
    write_outputs,
)

__all__ = ["FAILS", "FIGURES", "HOLDS", "PARTLY", "REPORT", "REPORT_FIGURE8", "UNMEASURABLE", "Analysis", "Claim",
           "CurveSplit", "analyse", "bootstrap", "compare_fronts", "density_analysis", "density_markdown",
           "evaluate_claims", "experiment_markdown", "fair_comparisons", "figure8_markdown", "front_at", "main",
           "pareto_front", "percent_verdict", "report_density_note", "report_implied_edges", "spearman",
           "spearman_test", "split_curve", "summary_markdown", "trend_verdict", "write_charts", "write_outputs"]

if __name__ == "__main__":
    sys.exit(main())
