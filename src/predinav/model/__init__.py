"""The navigation model of Sec. 3-4: head direction, place and grid cells, the graph.

It never imports the simulator: contexts are its only input.
"""
