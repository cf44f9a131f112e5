from anytimefusion.cli import main

raise SystemExit(main())
