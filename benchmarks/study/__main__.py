"""``python -m benchmarks.study``."""

from benchmarks.study.runner import main

raise SystemExit(main())
