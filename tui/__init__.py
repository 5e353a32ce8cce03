"""The Textual chat front end: talks to the assistant (and reads the sim, profiles and
liveliness) only over the bus."""
