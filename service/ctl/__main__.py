from service.ctl.commands import main

raise SystemExit(main())
