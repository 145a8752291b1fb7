"""tools/bench as a package (tools/bench is its command line). Modules:

    config   targets, error keys, goals (Goal), the ladders and the per-size SIZES table
    scenes   scene files (paths, copies with bake overrides) and the labels of settings
    running  Programs (the four binaries), run_scene -> SceneResult, machine_info
    metrics  medians, time and beams to error on the log-log lower envelope (Crossing), ratios
    goals    the verdicts (cross-checks, beam and speed goals) and the exit status they give
    report   bench.csv, bench_runs.csv, the plots and benchmarks.md
    cli      the command line: main(argv) -> exit status

Tests: tools/caustic_bench/tests (pytest; ctest bench.pytest).
"""
