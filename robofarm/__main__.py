from robofarm.cli import main

raise SystemExit(main())
