"""The operator console (a static single-page app over the REST API) and the offline Swagger UI."""
