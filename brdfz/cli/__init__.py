"""The command line: a thin click layer over the library. Each module adds its commands."""
