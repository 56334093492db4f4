// The JSON-schema acceptance rules of Foxglove Studio 1.48's MCAP reader (parseJsonSchema in
// @foxglove/mcap-support, as bundled in @foxglove/studio-base 1.48.0), ported without the
// message post-processing. checkChannelSchema() returns the problem text Foxglove would list in
// its Problems tab for that channel, or null if Foxglove accepts it. Only json/jsonschema
// channels are checked; other encodings return null.

function addFieldsRecursive(schema, typeName, keyPath) {
  if (schema.type !== "object") {
    throw new Error(`Expected "type": "object" for schema ${typeName}, got ${JSON.stringify(schema.type)}`);
  }
  for (const [fieldName, fieldSchema] of Object.entries(schema.properties)) {
    const where = keyPath.concat(fieldName).join(".");
    if (Array.isArray(fieldSchema.oneOf)) {
      if (fieldSchema.oneOf.every((alternative) => typeof alternative.const === "number")) continue;
      throw new Error(`Unsupported type for ${where}: oneOf alternatives must have number values`);
    }
    switch (fieldSchema.type) {
      case "boolean":
      case "number":
      case "integer":
        break;
      case "string":
        if (fieldSchema.contentEncoding !== undefined && fieldSchema.contentEncoding !== "base64") {
          throw new Error(`Unsupported contentEncoding ${JSON.stringify(fieldSchema.contentEncoding)} in ${where}`);
        }
        break;
      case "object":
        addFieldsRecursive(fieldSchema, `${typeName}.${fieldName}`, keyPath.concat(fieldName));
        break;
      case "array": {
        const itemSchema = fieldSchema.items;
        switch (itemSchema.type) {
          case "boolean":
          case "number":
          case "integer":
            break;
          case "string":
            if (itemSchema.contentEncoding != undefined) {
              throw new Error(`Unsupported contentEncoding ${JSON.stringify(itemSchema.contentEncoding)} for array item ${where}`);
            }
            break;
          case "object":
            addFieldsRecursive(fieldSchema.items, `${typeName}.${fieldName}`, keyPath.concat(fieldName));
            break;
          default:
            throw new Error(`Unsupported type ${JSON.stringify(itemSchema.type)} for array item ${where}`);
        }
        break;
      }
      case "null":
      default:
        throw new Error(`Unsupported type ${JSON.stringify(fieldSchema.type)} for ${where}`);
    }
  }
}

/** channel: @mcap/core Channel; schema: @mcap/core Schema or undefined */
export function checkChannelSchema(channel, schema) {
  if (channel.messageEncoding !== "json") return null;
  try {
    if (schema != undefined && schema.encoding !== "jsonschema") {
      throw new Error(
        `Message encoding ${channel.messageEncoding} with schema encoding '${schema.encoding}' is not supported (expected jsonschema or no schema)`,
      );
    }
    if (schema != undefined && schema.data.length > 0) {
      const parsed = JSON.parse(new TextDecoder().decode(schema.data));
      if (typeof parsed !== "object") throw new Error(`Invalid schema, expected JSON object, got ${typeof parsed}`);
      addFieldsRecursive(parsed, schema.name, []);
    }
    return null;
  } catch (err) {
    return `Error in topic ${channel.topic} (channel ${channel.id}): ${err.message}`;
  }
}
