import sys

try:
    from nrcgen.cli import main
except KeyboardInterrupt:  # Ctrl-C while numpy and scipy load
    sys.stderr.write("nrcgen: interrupted\n")
    raise SystemExit(130) from None  # cli.EXIT_INTERRUPTED, not yet imported

raise SystemExit(main())
