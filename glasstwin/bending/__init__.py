"""Glass that bends: plate theory (:mod:`.theory`), the sheet as a plate on its supports (:mod:`.plate`, with
stretching in :mod:`.membrane`) and the MuJoCo flex reference it is checked against (:mod:`.reference`)."""
