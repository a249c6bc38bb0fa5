# Several markers published at once.
Marker[] markers
