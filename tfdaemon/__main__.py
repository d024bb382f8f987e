from tfdaemon.cli import main

raise SystemExit(main())
