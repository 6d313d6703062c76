"""Command-line interface (filled in by the training/evaluation layers)."""


def main(argv=None):
    raise SystemExit("cashmarl: CLI not available yet")
