"""Physics: the World of one scenario and the models it is built of."""
