"""The commands on top of everything else: the console entry points (:mod:`.commands`), the train
command (:mod:`.train`: key=value composition and run-folder checks), configs → objects
(:mod:`.config`), the run driver (:mod:`.run`: a :class:`wfjax.train.batch.Batch` with its run
folder), the library face (:mod:`.library`: ``wfjax.train``, ``wfjax.spec``, ``wfjax.batch``,
``wfjax.evaluate``), the evaluate command (:mod:`.evaluate`) and the basis-function generator
(:mod:`.make_basis`)."""
