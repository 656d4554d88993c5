"""The Franka Panda touches: the bundled data extract (:mod:`.data`), the estimator options
fixed for them (:mod:`.estimates`), the app's replay items (:mod:`.replay`) and the report
(``python -m app.franka.report``, :mod:`.report`)."""
