"""After a run: the Rerun recorder (:mod:`.recorder`), reading a recording back (:mod:`.read`) and the
equipment timetable (:mod:`.timetable`)."""
