"""What the tests and the benchmarks share to drive and judge the project from outside it:
ground truths made by MuJoCo alone (``pair_truth``, ``stress_truth``), Debian's Chromium as
every browser run starts it (``chromium``), a viser websocket client without a browser
(``raw_client``), the estimator's generated inputs and their checks (``fuzz``), the
analyzer's generated logs (``logs``), the cone's brute-force reference (``cone_reference``),
the realistic mix's pushes, noise and sliding tracks (``contacts``) and a cut recording read
back (``recordings``).

Tests import this package, never ``benchmarks``; the benchmarks import it too. No module of
``estimator`` or ``app`` imports it."""
