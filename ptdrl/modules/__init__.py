"""Networks of PTDRL: ConvVAE, MDN-RNN, Q-network, context classifier, the world-model transform."""
