"""The user study's commands: free demonstrations into a demo pool (``free``), the four-phase
session protocol and its per-phase policies (``session``), and the study's statistics
(``analysis``). They drive runs (``clfd_jax.running``) with a person as the demonstrator
(``clfd_jax.human``), so they sit above both."""
