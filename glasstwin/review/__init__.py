"""After a run: the Rerun recorder (:mod:`.recorder`, the run's hooks; the scene's entities from
:mod:`.scene_to_rerun`, the viewer's layout from :mod:`.layout`, the summary and report from :mod:`.report`),
reading a recording back (:mod:`.read`) and the equipment timetable (:mod:`.timetable`)."""
