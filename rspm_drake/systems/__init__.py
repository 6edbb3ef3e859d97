"""The systems layer: thin Drake LeafSystems (controllers, signal sources, the explicit plant,
the closed-chain prototype, sensors, the ankle) over the model and control layers.
"""
