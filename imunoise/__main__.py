"""``python -m imunoise`` runs the command-line interface."""

from imunoise.cli.main import main

raise SystemExit(main())
