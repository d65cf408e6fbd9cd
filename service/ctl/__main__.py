from service.ctl.cli import main

raise SystemExit(main())
