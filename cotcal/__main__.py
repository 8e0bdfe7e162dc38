from cotcal.cli import main

main()
