/* Swagger UI at /docs from the packaged assets: a file, not an inline script, so the page's CSP allows only
 * 'self' scripts. persistAuthorization is off: the API key entered under "Authorize" lives in this page's
 * memory only, never in localStorage. */
window.ui = SwaggerUIBundle({
  url: "/openapi.json",
  dom_id: "#swagger-ui",
  layout: "BaseLayout",
  deepLinking: true,
  showExtensions: true,
  showCommonExtensions: true,
  validatorUrl: null, // no call-out to the public validator service
  persistAuthorization: false,
  presets: [SwaggerUIBundle.presets.apis, SwaggerUIBundle.SwaggerUIStandalonePreset],
});
