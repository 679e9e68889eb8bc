"""`python -m engine` is the `statematch` command."""

from engine.cli.main import main

raise SystemExit(main())
