"""A law of one's own for rspm-drake: computed torque with integral action (``pid``)."""
