"""The reports: the paper's reproduction (Tables IV and V), the prototype validation,
animations and the workspace figure. Each computes findings first, then renders them.
"""
