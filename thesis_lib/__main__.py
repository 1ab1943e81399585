from thesis_lib.cli import main

raise SystemExit(main())
