"""The navigation model of Sec. 3-4: head direction, place and grid cells, the navigation graph. Never imports the simulator."""
