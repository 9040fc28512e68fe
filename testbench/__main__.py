from testbench.cli import main

raise SystemExit(main())
