"""One module per `hil` subcommand: parse nothing, print results."""
