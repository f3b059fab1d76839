from franka_icem.cli import main

main()
