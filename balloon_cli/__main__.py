from balloon_cli.cli import main

main()
