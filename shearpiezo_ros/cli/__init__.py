"""The shearpiezo command-line tool: one module per subcommand."""
