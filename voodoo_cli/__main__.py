from voodoo_cli.cli import main

main()
