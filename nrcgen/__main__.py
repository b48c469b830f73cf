from nrcgen.cli import main

raise SystemExit(main())
