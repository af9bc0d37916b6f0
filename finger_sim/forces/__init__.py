"""Force elements: ligament fibre-recruitment law, linear springs, paths, body forces."""
