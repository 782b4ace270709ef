"""The block-world simulator of Sec. 5.1: scenarios, world, agent motion, ray casting.

It never imports the model.
"""
